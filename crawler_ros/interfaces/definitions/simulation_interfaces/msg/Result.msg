# The outcome of a simulation_interfaces service call. Codes above 100 are defined by the
# individual services.

uint8 RESULT_FEATURE_UNSUPPORTED = 0  # the simulator does not implement this (see GetSimulatorFeatures)
uint8 RESULT_OK = 1
uint8 RESULT_NOT_FOUND = 2            # e.g. an entity name that does not exist
uint8 RESULT_INCORRECT_STATE = 3      # the simulator is not in a state that allows the call
uint8 RESULT_OPERATION_FAILED = 4     # supported and well-formed, but it failed: see error_message

uint8 result
string error_message                  # why, when result is not RESULT_OK
