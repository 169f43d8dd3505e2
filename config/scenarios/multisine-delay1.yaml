# A rich multisine through zero on a drive with one sample of input delay.
# Pair with config/drive-delay1.yaml; config/drive.yaml shows the delay-blind loop.
name: multisine-delay1
duration: 60.0
sample_time: 0.02
seed: 7
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 1
reference:
  - {until: 1.0, constant: 0.0}
  - {offset: 1.0, sines: [{amplitude: 2.0, frequency_hz: 0.30}, {amplitude: 1.5, frequency_hz: 0.77, phase: 0.4}, {amplitude: 1.0, frequency_hz: 1.90, phase: 1.1}]}
metrics:
  settle_time: 5.0
