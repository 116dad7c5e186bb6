# lso_display: every parameter with its default (SI; limits drawn in degrees / metres).
# ros2 run ship_motion_predictor lso_display --ros-args --params-file config/lso_display.yaml
# then open the URL it prints.  All parameters are read-only (fixed at start-up).
lso_display:
  ros__parameters:
    # TCP port of the web page (0 = any free port, printed), range [0, 65535] (read-only: fixed at start-up)
    port: 8765
    # address to serve on (127.0.0.1 = this machine only) (read-only: fixed at start-up)
    bind_address: "127.0.0.1"
    # frames pushed to the page per second [Hz], range [1, 60] (read-only: fixed at start-up)
    update_rate_hz: 10.0
    # measured history shown left of now [s], range [5, 600] (read-only: fixed at start-up)
    history_s: 60.0
    # forecast shown right of now (drawn only up to the trust horizon) [s], range [1, 60] (read-only: fixed at start-up)
    forecast_s: 12.0
    # draw the prediction made this long ago over the measured motion [s], range [0, 60] (read-only: fixed at start-up)
    prediction_lag_s: 6.0
    # an input older than this (wall clock) shows NO-GO / STALE [s], range [0.1, 60] (read-only: fixed at start-up)
    stale_after_s: 1.0
    # forecast band +- k sigma, range [0, 10] (read-only: fixed at start-up)
    band_k: 2.0
    # ramp x from the CG (+ forward) for the measured ramp motion; as the predictor's [m], range [-1000, 1000] (read-only: fixed at start-up)
    ramp_x_m: -150.9
    # pitch limit drawn (+-); as the landing-window logic's [deg], range [0.01, 90] (read-only: fixed at start-up)
    pitch_limit_deg: 3.0
    # ramp displacement limit drawn (+-); as the landing-window logic's [m], range [0.01, 100] (read-only: fixed at start-up)
    ramp_z_limit_m: 1.25
    # optional measured heave (PointStamped point.z, e.g. /sim/heave); empty = the measured ramp is the pitch part -x theta (read-only: fixed at start-up)
    heave_topic: ""
    # the radar line is stale (red) when the newest scan used is older than this (3 rotations of 2.5 s) [s], range [0.1, 600] (read-only: fixed at start-up)
    radar_stale_after_s: 7.5
    # period of /diagnostics (wall clock) [s], range [0.1, 60] (read-only: fixed at start-up)
    diagnostics_period_s: 1.0
