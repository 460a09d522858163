# Open loop against the calibrated closed loop, at the same stroke per period (N = 2).
# Map displacement per stroke: --column displacement_per_stroke
crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0, friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
periods: 60
vary:
  gait: [backward, lean, forward]
  closed_loop: [false, true]
  amplitude: {from: 0.25, to: 12.0, count: 48}
