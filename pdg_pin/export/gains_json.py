def write(job): raise NotImplementedError
GAINS_FORMAT="pdg_pin.gains/1"
def read_gains(path, robot): raise NotImplementedError
