# Two axes of the lesson's motor for config/two-axes.yaml (drivectl sim / drivectl emulate):
# x is the lesson itself; y carries a heavier load that steps at 10 s, on the same reference.
name: two-axes
duration: 30.0
seed: 14                       # each axis's seed: this + its place, unless it says seed:
axes:
  - &lesson
    name: x
    sample_time: 0.02
    plant:
      segments:
        - {start: 0.0,  inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
        - {start: 15.0, inertia: 0.032, viscous_friction: 0.100, torque_constant: 0.450, load_torque: 0.100}
      measurement_noise_std: 0.004
      process_noise_std: 0.001
      encoder_quantum: 0.01
      input_delay_samples: 0
    reference:
      - {until: 2.0, constant: 0.0}
      - {until: 8.0, constant: 6.0}
      - {until: 14.0, constant: 10.0}
      - {until: 20.0, constant: 4.0}
      - {until: 26.0, offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
      - {offset: 7.0, sines: [{amplitude: 1.5, frequency_hz: 0.65}, {amplitude: 0.6, frequency_hz: 1.35}]}
    metrics:
      settle_time: 2.0
  - <<: *lesson
    name: y
    plant:
      segments:
        - {start: 0.0,  inertia: 0.030, viscous_friction: 0.090, torque_constant: 0.500, load_torque: 0.100}
        - {start: 10.0, inertia: 0.030, viscous_friction: 0.090, torque_constant: 0.500, load_torque: 0.300}
      measurement_noise_std: 0.004
      process_noise_std: 0.001
      encoder_quantum: 0.01
      input_delay_samples: 0
