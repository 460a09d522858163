# The state of a simulation, as set by SetSimulationState and read by GetSimulationState.

uint8 STATE_STOPPED = 0        # paused and reset to the start; it can be played or paused from here
uint8 STATE_PLAYING = 1
uint8 STATE_PAUSED = 2
uint8 STATE_QUITTING = 3       # the simulator stops and exits; its interfaces go away
uint8 STATE_NO_WORLD = 4       # no world is loaded
uint8 STATE_LOADING_WORLD = 5  # a world is being loaded

uint8 state
