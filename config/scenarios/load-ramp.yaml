# Constant speed while the load torque ramps up (in 0.5 s steps) from 0.04 to 0.54 N m and back.
name: load-ramp
duration: 30.0
sample_time: 0.02
seed: 37
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
    - {start: 5.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.090}
    - {start: 5.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.140}
    - {start: 6.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.190}
    - {start: 6.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.240}
    - {start: 7.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.290}
    - {start: 7.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.340}
    - {start: 8.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.390}
    - {start: 8.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.440}
    - {start: 9.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.490}
    - {start: 9.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.540}
    - {start: 15.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.490}
    - {start: 15.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.440}
    - {start: 16.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.390}
    - {start: 16.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.340}
    - {start: 17.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.290}
    - {start: 17.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.240}
    - {start: 18.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.190}
    - {start: 18.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.140}
    - {start: 19.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.090}
    - {start: 19.5, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 3.0, ramp: [0.0, 7.0]}
  - {constant: 7.0}
metrics:
  settle_time: 3.0
