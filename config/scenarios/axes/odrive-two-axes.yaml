# The two axes of config/odrive-two-axes.yaml: small BLDC motors at 10 ms, one with twice
# the inertia of the other, on the reference of that config.
name: odrive-two-axes
duration: 30.0
seed: 3
axes:
  - &bldc
    name: axis0
    sample_time: 0.01
    plant:
      segments:
        - {start: 0.0, inertia: 0.002, viscous_friction: 0.002, torque_constant: 1.0, load_torque: 0.02}
      measurement_noise_std: 0.004
      process_noise_std: 0.001
      encoder_quantum: 0.001   # rad/s: the ODrive sends its PLL estimate as a float32
      input_delay_samples: 0
    reference:
      - {until: 2.0, constant: 0.0}
      - {until: 8.0, constant: 6.0}
      - {until: 14.0, constant: 10.0}
      - {until: 20.0, constant: 4.0}
      - {offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
    metrics:
      settle_time: 2.0
  - <<: *bldc
    name: axis1
    plant:
      segments:
        - {start: 0.0, inertia: 0.004, viscous_friction: 0.003, torque_constant: 0.95, load_torque: -0.03}
      measurement_noise_std: 0.004
      process_noise_std: 0.001
      encoder_quantum: 0.001
      input_delay_samples: 0
