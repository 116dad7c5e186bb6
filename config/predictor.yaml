# predictor: every parameter with its default (SI; heading in degrees, the paper's beta).
# ros2 run ship_motion_predictor predictor --ros-args --params-file config/predictor.yaml
# All but the read-only ones can be changed live (ros2 param set); invalid values are rejected with a reason.
predictor:
  ros__parameters:
    # prediction horizon T of predicted_pitch (rounded to the grid; <= max_horizon_s) [s], range [0, 60]
    horizon_s: 6.0
    # T_max, end of predicted_pitch_trajectory [s], range [0, 60]
    max_horizon_s: 12.0
    # kernel = Kaplan's truncated kernel (Eq. 39); hybrid = kernel + Kalman wave forecast; adaptive = hybrid corrected online from /ship/imu (the hybrid until a correction beats it, and without /ship/imu); radar = adaptive blended with the wave-radar look-ahead (/wave_radar/elevation), one of: kernel, hybrid, adaptive, radar
    method: "adaptive"
    # effective kernel length tau_e (Eq. 37) [s], range [1, 600]
    kernel_length_s: 36.0
    # predictions start with this much probe history, before kernel_length_s is buffered (the rest of the kernel counts in the std); 0 = only with kernel_length_s buffered [s], range [0, 600]
    min_history_s: 18.0
    # prediction grid rate (input is resampled to it) [Hz], range [0.5, 100]
    rate_hz: 10.0
    # probe x from the CG; < 0 = L/2 + 15.24 m [m], range [-1, 1000]
    probe_x_m: -1.0
    # ship speed V for the kernel (the initial one with follow_ship_velocity) [m/s], range [0, 30]
    speed_m_s: 10.28888888888889
    # the kernel follows V from /ship/velocity twist.linear.x (rebuilt off the data path when it moves by more than speed_rebuild_threshold_m_s)
    follow_ship_velocity: true
    # speed change that triggers a kernel rebuild [m/s], range [0.01, 10]
    speed_rebuild_threshold_m_s: 0.5
    # relative wave heading beta: 0 head seas, 90 beam seas from port, -90 from starboard (following seas beyond 90 are refused at speed); the initial one with follow_ship_heading [deg], range [-180, 180]
    heading_deg: 0.0
    # beta follows the ship's yaw from /ship/imu's orientation: beta = waves' direction - yaw
    follow_ship_heading: true
    # relative-heading change that triggers a kernel rebuild [deg], range [0.1, 90]
    heading_rebuild_threshold_deg: 5.0
    # the waves' earth-frame direction: start = heading_deg at the first measured yaw (the waves keep it); parameter = waves_from_deg, one of: start, parameter
    waves_from_source: "start"
    # direction the waves come from, ENU (counter-clockwise from east), with waves_from_source = parameter [deg], range [-180, 180]
    waves_from_deg: 0.0
    # built-in ship (when rao_csv is empty); box = the closed form of the hull particulars below, one of: forrestal, box
    ship: "forrestal"
    # with ship box: the hull's length between perpendiculars L; 0 = not given [m], range [0, 2000]
    length_m: 0.0
    # with ship box: the hull's beam B; 0 = not given [m], range [0, 500]
    beam_m: 0.0
    # with ship box: the hull's draught T; 0 = not given [m], range [0, 100]
    draft_m: 0.0
    # with ship box: the hull's block coefficient C_B; 0 = not given, range [0, 1]
    block_coefficient: 0.0
    # RAO table CSV path (empty = the built-in ship)
    rao_csv: ""
    # reject |eta| above this [m], range [0.1, 100]
    eta_limit_m: 15.0
    # reject jumps faster than this against the last good sample (spikes) [m/s], range [0.1, 1000]
    rate_limit_m_s: 10.0
    # longer input gaps restart the buffer (refilling); shorter ones are bridged [s], range [0.05, 60]
    max_gap_s: 1.0
    # time constant of the engine's exponentially weighted online residuals against /ship/imu (online skill and the model-error term of the std; sample time) [s], range [10, 86400]
    skill_window_s: 600.0
    # periodic heavy work (wave model refit, statistics) started at grid sample k is applied at k + this, from a worker thread [s], range [0, 60]
    background_delay_s: 1.0
    # publish predicted_pitch_trajectory
    publish_trajectory: true
    # frame_id of the outputs (read-only: fixed at start-up)
    frame_id: "base_link"
    # history depth of the best-effort /wave_height subscription, range [1, 10000] (read-only: fixed at start-up)
    input_queue_depth: 50
    # history depth of the reliable outputs: a subscriber that stalls for this many predictions (10 s at 10 Hz) loses none, range [1, 10000] (read-only: fixed at start-up)
    output_queue_depth: 100
    # period of /diagnostics (wall clock) [s], range [0.1, 60] (read-only: fixed at start-up)
    diagnostics_period_s: 1.0
    # publish /deck_motion_trajectory and /landing_window
    publish_deck: true
    # ramp (round-down) x from the CG, + toward the bow [m], range [-1000, 1000]
    ramp_x_m: -150.9
    # hook touchdown point x from the CG [m], range [-1000, 1000]
    touchdown_x_m: -81.65909657091846
    # |pitch| limit of a landing window [deg], range [0.01, 90]
    pitch_limit_deg: 3.0
    # |ramp vertical displacement| limit [m], range [0.01, 100]
    ramp_z_limit_m: 1.25
    # |touchdown point vertical displacement| limit [m], range [0.01, 100]
    touchdown_z_limit_m: 0.75
    # |vertical velocity| limit of the ramp and the touchdown point [m/s], range [0.01, 100]
    deck_vz_limit_m_s: 2.0
    # landing-window margin in standard deviations, range [0, 10]
    k_sigma: 2.0
    # minimum landing window [s], range [0.1, 60]
    min_window_s: 5.0
    # no /wave_height for this long (wall clock): /landing_window red, stale [s], range [0.1, 60]
    stale_after_s: 1.0
    # next window announced: trusted = its minimum length within the trust horizon; trusted_start = its start, one of: trusted, trusted_start
    window_rule: "trusted"
    # 0: windows by the k_sigma margin; in (0, 1): a window is announced when the probability that the motion stays within the limits over all of it is at least this, range [0, 0.999]
    window_probability: 0.0
    # online relative rms pitch error up to which a horizon is trusted, range [0.01, 10]
    trust_threshold: 0.5
