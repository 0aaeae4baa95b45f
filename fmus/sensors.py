"""Sensors shared by the plants: the cable-angle sensor."""
from .checks import ModelInputError, Parameter, require_nonnegative

#: The sensor's parameters as the plants declare them (the 3D plant adds a
#: theta_l_noise_std for its second angle, see :func:`noise_parameter`).
NOISE_SEED = Parameter("noise_seed", 0, None, "seed of the sensor noise generator (phi_l draws the same sequence "
                       "in both plants)", ">= 0", type="Integer")


def noise_parameter(angle):
    """The noise standard deviation of the sensor of ``angle`` (e.g. "phi_l")."""
    return Parameter(f"{angle}_noise_std", 0.1, "rad", f"standard deviation of the {angle} sensor noise", ">= 0")


#: draws taken from the generator at once
DRAWS_PER_CALL = 64


class CableAngleSensor:
    """The swing-angle sensor: true angle plus zero-mean Gaussian noise.

    One sample per call, drawn from numpy's PCG64 generator seeded with
    ``noise_seed``, so the same seed gives the same measurement sequence.
    """

    def __init__(self, noise_std=0.1, noise_seed=0, channel=0, name="phi_l_noise_std"):
        require_nonnegative(name, noise_std)
        if not (isinstance(noise_seed, int) or (isinstance(noise_seed, float) and noise_seed.is_integer())) \
                or noise_seed < 0:
            raise ModelInputError(f"noise_seed must be a non-negative integer, got {noise_seed!r}")
        import numpy  # the only third-party import at FMU run time

        self.noise_std = noise_std
        # Channel 0 is the planar plant's stream; other channels (the 3D
        # plant's second swing angle) draw from independent streams of the seed.
        seed = int(noise_seed) if channel == 0 else [int(noise_seed), int(channel)]
        self._normal = numpy.random.Generator(numpy.random.PCG64(seed)).standard_normal
        self._draws = []  # the next draws, last first

    def measure(self, phi_l):
        draws = self._draws
        if not draws:
            # A block of draws is the same sequence as one draw per call (numpy's
            # Generator fills arrays value by value); one call to numpy per
            # step cost more than the rest of the sensor.
            draws[:] = self._normal(DRAWS_PER_CALL).tolist()
            draws.reverse()
        return phi_l + self.noise_std * draws.pop()
