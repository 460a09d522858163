# A gait file for crawler_gait (gait: file, gait_file: config/gait_example.yaml): one period,
# in the form of the schedule: of `crawler-ros simulate` (steps and nested repeats).
# This is the paper's backward gait with amplitude eta*tau = 6 in phases of 0.5 s, each
# phase split in two halves to show the nesting.
- repeat: 2
  steps:
    - {duration: 0.25, eps_rate: [0.0, -12.0]}
- repeat: 2
  steps:
    - {duration: 0.25, eps_rate: [12.0, 0.0]}
- {duration: 0.5, eps_rate: [-12.0, 12.0]}
