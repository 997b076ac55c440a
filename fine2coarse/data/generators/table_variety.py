"""placeholder"""
SUBTYPES = ()
def generate(rng, subtype):
    raise ValueError(subtype)
