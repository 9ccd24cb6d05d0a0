def write(job): raise NotImplementedError
