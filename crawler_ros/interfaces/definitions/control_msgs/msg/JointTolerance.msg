# How far a joint may be from its set-point. 0: not given (the server's default applies);
# -1: no limit at all.
string name
float64 position      # rad or m
float64 velocity      # rad/s or m/s
float64 acceleration  # rad/s^2 or m/s^2
