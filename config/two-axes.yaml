# drivectl config for two axes on one bus: the lesson's motor twice, drivectl's own protocol
# on node ids 1 and 2 (README, "Several axes").  Every axis is a full axis config (the keys
# of config/drive.yaml but the bus's); YAML's anchor (&) and merge key (<<) let the second
# axis say only what differs from the first.
# Units: seconds, rad/s, the drive's torque command unit (N*m unless the drive scales it).
can:                           # the bus: python-can's own can.Bus arguments, and max_load
  interface: socketcan
  channel: vcan0               # can0 on a drive controller
  # bitrate: 500000            # for the bus budget (socketcan takes the rate from ip link)
  max_load: 0.8                # refuse a config whose periodic frames need more of the bus
can_log: null                  # .log (candump), .asc or .blf, or null: every axis's frames
log_interval: 5.0              # s between status log lines (one per axis and one for the bus)
axes:
  - &lesson-axis
    name: x                    # letters, digits, _ and -: log lines, drivectl reset --axis
    sample_time: 0.02          # s; must equal this drive's feedback period
    reference_model: {time_constant: 0.20}
    estimator:
      kind: rls
      memory: 10.0
      dead_zone: 0.015
      physical_bounds:
        inertia: [0.01, 0.1]
        viscous_friction: [0.001, 0.4]
        torque_constant: [0.25, 1.2]
        load_torque: [-0.5, 0.5]
      initial: {inertia: 0.02, viscous_friction: 0.22, torque_constant: 0.4, load_torque: 0.0}
    control:
      torque_limit: 5.0
      input_delay_samples: 0
    wire:
      profile: drivectl
      dbc: drivectl.dbc
      node_id: 1               # DriveFeedback 0x181, TorqueCommand 0x201, ...
      max_counter_delta: 3
    enable: on_start
    status_rate: 10.0          # Hz, this axis's ControllerStatus frames
    telemetry: null            # this axis's CSV, or null (one file per axis)
    reference:
      source: profile
      profile:
        - {until: 2.0, constant: 0.0}
        - {until: 8.0, constant: 6.0}
        - {until: 14.0, constant: 10.0}
        - {until: 20.0, constant: 4.0}
        - {until: 26.0, offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
        - {offset: 7.0, sines: [{amplitude: 1.5, frequency_hz: 0.65}, {amplitude: 0.6, frequency_hz: 1.35}]}
    safety:
      group: all               # all: a stop of either axis stops both (coupled) | axis
      stop_mode: ramp
  - <<: *lesson-axis
    name: y
    wire:
      profile: drivectl
      dbc: drivectl.dbc
      node_id: 2               # DriveFeedback 0x182, TorqueCommand 0x202, ...
      max_counter_delta: 3
