# The lesson's motor with 20 % tolerances on each of its parameters (both of its load
# segments scaled alike), under the lesson's reference, against both estimators:
#   drivectl sweep config/sweeps/lesson-fleet.yaml --out out/lesson-fleet
name: lesson-fleet
draws: 2000
seed: 2026
configs: [../drive.yaml]
scenarios: [../scenarios/lesson.yaml]
grid:
  config.estimator.kind: [rls, normalized_gradient]
population:
  inertia:          {key: scenario.plant.segments.*.inertia,          scale: {uniform: [0.8, 1.2]}}
  viscous_friction: {key: scenario.plant.segments.*.viscous_friction, scale: {uniform: [0.8, 1.2]}}
  torque_constant:  {key: scenario.plant.segments.*.torque_constant,  scale: {uniform: [0.8, 1.2]}}
  load_torque:      {key: scenario.plant.segments.*.load_torque,      scale: {uniform: [0.8, 1.2]}}
merit: rms_tracking_error
worst: 5
