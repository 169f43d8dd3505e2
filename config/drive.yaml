# drivectl drive config: the controller of one axis.
# Units: seconds, rad/s, the drive's torque command unit (N*m unless the drive scales it).
sample_time: 0.02              # s; must equal the drive's feedback period
reference_model: {time_constant: 0.20}   # s; a_m = exp(-Ts/tau_m), b_m = 1 - a_m
estimator:
  kind: rls                    # rls (recursive least squares) | normalized_gradient (the lesson's law)
  memory: 10.0                 # s, rls: the forgetting factor's memory
  dead_zone: 0.015             # rad/s; rls: the noise level's prior (then learnt online);
                               # normalized_gradient: no adaptation while |prediction error| <= this
  gain: 0.55                   # normalized_gradient only: gamma, 0 < gamma < 2
  normalization: 1.0           # normalized_gradient only: delta > 0
  # The motor's prior ranges (SI units; only ratios to the inertia matter): drivectl maps
  # them to the (a, b, d) box at whatever sample_time says (README, "The drive config").
  # These hold every motor of config/scenarios/ (as ratios: the heavy motor, 0.15 kg*m^2,
  # is the same (a, b, d) as one of 0.1 with its friction, torque constant and load scaled
  # down alike): narrow them to your motor's datasheet values and tolerances.
  physical_bounds:
    inertia: [0.01, 0.1]             # kg*m^2, motor and load
    viscous_friction: [0.001, 0.4]   # N*m*s/rad
    torque_constant: [0.25, 1.2]     # N*m per command unit
    load_torque: [-0.5, 0.5]         # N*m
  initial: {inertia: 0.02, viscous_friction: 0.22, torque_constant: 0.4, load_torque: 0.0}
  # period: 0.01               # s, rls: regress on means of blocks this long at faster sampling
control:
  torque_limit: 5.0            # command saturates at +-torque_limit
  input_delay_samples: 0       # n: u[k] first acts over [t_k+n, t_k+n+1)
  # torque_rate_limit: 250.0   # command units per second (optional)

# --- the daemon (drivectl run); drivectl sim uses its own virtual bus and the scenario's reference
can:                           # python-can's own can.Bus arguments
  interface: socketcan
  channel: vcan0               # can0 on a drive controller
  # bitrate: 500000
wire:
  profile: drivectl            # the wire profile (config/drivectl.dbc)
  dbc: drivectl.dbc            # relative to this file
  node_id: 1                   # ids = base + node id (DriveFeedback 0x180 + node, ...)
  max_counter_delta: 3         # up to two lost frames; a larger counter jump resynchronizes
enable: on_start               # on_start | on_setpoint (a Setpoint frame's enable request)
status_rate: 10.0              # Hz, ControllerStatus frames
log_interval: 5.0              # s between status log lines (latency p50/p99/max)
telemetry: null                # CSV path, or null
can_log: null                  # .log (candump), .asc or .blf, or null
reference:
  source: profile              # profile | can (Setpoint frames)
  profile:                     # the lesson's reference, in time since the loop started
    - {until: 2.0, constant: 0.0}
    - {until: 8.0, constant: 6.0}
    - {until: 14.0, constant: 10.0}
    - {until: 20.0, constant: 4.0}
    - {until: 26.0, offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
    - {offset: 7.0, sines: [{amplitude: 1.5, frequency_hz: 0.65}, {amplitude: 0.6, frequency_hz: 1.35}]}
  setpoint_timeout: 0.1        # s (source: can): older than this a setpoint is stale ...
  stale_hold: 0.5              # s ... and is held this long ...
  stale_ramp: 20.0             # rad/s^2 ... then ramped to zero at this rate

safety:                        # the supervisor's monitors (README, "The safety supervisor"); defaults
  # feedback_timeout: 0.06     # s without valid feedback: zero torque, SAFE_STOP (default 3 periods, >= 10 ms)
  invalid_frames: 5            # more rejected frames than this ...
  invalid_window: 1.0          # s ... in this window: FAULT
  max_speed: 100.0             # rad/s: a controlled stop beyond this ...
  overspeed_margin: 0.2        # ... and FAULT beyond max_speed * (1 + margin)
  residual_threshold: 0.5      # rad/s RMS prediction error over ...
  residual_window: 0.5         # s: adaptation frozen, FALLBACK
  bound_contact_time: 2.0      # s an estimate pinned at a bound: FALLBACK
  saturation_share: 0.5        # saturated for more than this share of ...
  saturation_window: 1.0       # s: adaptation frozen while it lasts
  excitation_window: 1.0       # s of the excitation monitor's information matrix
  stop_mode: ramp              # ramp (SS1-like) | torque_off (STO-like)
  stop_decel: 20.0             # rad/s^2 of the stop ramp
  standstill_speed: 0.2        # rad/s: the ramp has stopped the motor
  stop_timeout: 5.0            # s: the ramp gives up and cuts torque
  trust_time: 2.0              # s of good prediction before FALLBACK returns to ADAPTIVE
  start_mode: adaptive         # adaptive | fallback (the PI on estimator.initial, commissioning)
  fallback_learning: true      # in FALLBACK a copy of the estimator learns; ADAPTIVE again on its own
  delay_mismatch: fallback     # the drive announces another input delay: fallback (hold FALLBACK) | warn
