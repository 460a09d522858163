# Random draws: N from 1 to 5, F- and amplitude uniform in their ranges (log for amplitude).
crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0, friction_backward: 1.5}
gait: {name: lean, amplitude: 6.0, phase_duration: 1.0}
periods: 80
random: {count: 4000, seed: 1}
vary:
  friction_backward: {from: 1.02, to: 5.0}
  amplitude: {from: 0.2, to: 20.0, log: true}
  segments: {from: 1, to: 5}
