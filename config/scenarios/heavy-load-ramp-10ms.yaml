# A heavy motor at 10 ms, its load ramping up in 0.1 N m steps every second at constant speed, released at 20 s.
name: heavy-load-ramp-10ms
duration: 30.0
sample_time: 0.01
seed: 79
plant:
  segments:
    - {start: 0.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.000}
    - {start: 6.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.100}
    - {start: 7.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.200}
    - {start: 8.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.300}
    - {start: 9.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.400}
    - {start: 20.0, inertia: 0.100, viscous_friction: 0.200, torque_constant: 1.000, load_torque: 0.000}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 4.0, ramp: [0.0, 5.0]}
  - {constant: 5.0}
metrics:
  settle_time: 4.0
