# drivectl config for the two axes of one ODrive board (or two ODrives) on CAN Simple:
# node ids 0 and 1 (README, "Several axes" and "Using an ODrive").  Edit as
# config/odrive.yaml says, for each axis.
# Units: seconds, rad/s, N*m (the ODrive's torque mode takes N*m).
can:
  interface: socketcan
  channel: can0                # the CAN adapter (bitrate set with ip link, as the ODrive's)
  # bitrate: 500000
  max_load: 0.8
can_log: null
log_interval: 5.0
axes:
  - &odrive-axis
    name: axis0
    sample_time: 0.01          # s; the ODrive's encoder message period
    reference_model: {time_constant: 0.20}
    estimator:
      kind: rls
      memory: 10.0
      dead_zone: 0.015
      physical_bounds:
        inertia: [0.0005, 0.02]
        viscous_friction: [0.00005, 0.02]
        torque_constant: [0.7, 1.3]
        load_torque: [-0.3, 0.3]
      initial: {inertia: 0.002, viscous_friction: 0.002, torque_constant: 1.0, load_torque: 0.0}
    control:
      torque_limit: 1.0
      input_delay_samples: 0
    wire:
      profile: odrive
      firmware: "0.6"
      node_id: 0               # axis.config.can.node_id: ids 0x000-0x01F
      heartbeat_period: 0.1
      heartbeat_timeout: 0.3
      state_timeout: 1.0
      estop_on_fault: false
      readings_period: 0.5
    host:                      # this axis's Setpoint 0x301 and ControllerStatus 0x281
      node_id: 1
      dbc: drivectl.dbc
    enable: on_start
    status_rate: 10.0
    telemetry: null
    reference:
      source: profile
      profile:
        - {until: 2.0, constant: 0.0}
        - {until: 8.0, constant: 6.0}
        - {until: 14.0, constant: 10.0}
        - {until: 20.0, constant: 4.0}
        - {offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
    safety:
      group: all
      stop_mode: ramp
  - <<: *odrive-axis
    name: axis1
    wire:
      profile: odrive
      firmware: "0.6"
      node_id: 1               # ids 0x020-0x03F
      heartbeat_period: 0.1
      heartbeat_timeout: 0.3
      state_timeout: 1.0
      estop_on_fault: false
      readings_period: 0.5
    host:
      node_id: 2               # Setpoint 0x302, ControllerStatus 0x282
      dbc: drivectl.dbc
