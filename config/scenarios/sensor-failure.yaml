# The lesson's reference; the encoder goes noisy for 2 s at 9 s (the supervisor falls back
# to the PI and returns), then the feedback stops for good at 22 s (SAFE_STOP, zero torque).
name: sensor-failure
duration: 30.0
sample_time: 0.02
seed: 5
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 2.0, constant: 0.0}
  - {until: 8.0, constant: 6.0}
  - {until: 14.0, constant: 10.0}
  - {until: 20.0, constant: 4.0}
  - {offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
faults:
  - {kind: noise_burst, start: 9.0, duration: 2.0, magnitude: 1.0}
  - {kind: stop_publishing, start: 22.0, duration: 8.0}
metrics:
  settle_time: 2.0
