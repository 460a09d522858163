# The lean gait of a three-segment crawler: one leg moved back at a time, leaning on the
# other three; backward motion needs F- < 3 F+ (F+ = 1).
crawler: {stiffness: [1.0, 1.0, 1.0], rest_length: [1.0, 1.0, 1.0], friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: lean, amplitude: 6.0, phase_duration: 1.0}
periods: 60
vary:
  friction_backward: {from: 1.02, to: 4.0, count: 60}
  amplitude: {from: 0.25, to: 12.0, count: 60}
