# Demo for `crawler-ros simulate`: the paper's two-segment crawler with F+ < F- < 2F+,
# 10 periods of the backward gait then 10 of the forward gait (amplitude eta*tau = 8).
crawler:
  stiffness: [1.0, 1.0]        # k_i, one per segment
  rest_length: [1.0, 1.0]      # L_i
  friction_forward: 1.0        # F+: one value, or one per leg
  friction_backward: 1.5       # F-
initial:
  eps: [0.0, 0.0]
  legs: [0.0, 1.0, 2.0]
schedule:
  - repeat: 10                 # backward gait, eq. (example) of the paper
    steps:
      - {duration: 1.0, eps_rate: [0.0, -8.0]}
      - {duration: 1.0, eps_rate: [8.0, 0.0]}
      - {duration: 1.0, eps_rate: [-8.0, 8.0]}
  - repeat: 10                 # forward gait, eq. (example2)
    steps:
      - {duration: 1.0, eps_rate: [8.0, -8.0]}
      - {duration: 1.0, eps_rate: [-8.0, 0.0]}
      - {duration: 1.0, eps_rate: [0.0, 8.0]}
