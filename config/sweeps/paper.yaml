# The paper's strategies over (F-/F+, amplitude), both friction regimes (F+ = 1, so the
# friction_backward axis is F-/F+): F+ < F- < 2F+ (hexagon) and F- > 2F+ (triangle).
# crawler-ros sweep config/sweeps/paper.yaml --out runs/paper
crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0, friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
periods: 60
vary:
  gait: [backward, forward, both_ways, sawtooth]
  friction_backward: {from: 1.02, to: 3.0, count: 50}
  amplitude: {from: 0.25, to: 10.0, count: 50}
