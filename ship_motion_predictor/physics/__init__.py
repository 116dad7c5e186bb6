"""Physics: units, encounter frequency (Eqs. 1-4), transfer functions, the kernels K_theta and
K_z (Eqs. 27-39), wave spectra, rotations."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("TransferFunction", "ClosedFormShip", "RaoTable", "OutOfTableError",
                     "closed_form_ship", "forrestal", "load_transfer_function", "read_rao_csv",
                     "write_rao_csv", "tabulate"),
                    ".transfer_function"),
    **dict.fromkeys(("MotionKernel", "EnergyFractions", "motion_kernel", "pitch_kernel",
                     "heave_kernel", "DEFAULT_EFFECTIVE_LENGTH_S"),
                    ".kernel"),
    **dict.fromkeys(("FollowingSeasError", "wave_number", "check_heading"),
                    ".encounter_frequency"),
    **dict.fromkeys(("knots_to_m_s", "m_s_to_knots", "deg_to_rad", "rad_to_deg"), ".units"),
    **dict.fromkeys(("convert_mss", "convert_mss_file"), ".mss_rao"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
