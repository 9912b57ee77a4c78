"""Studies built on :func:`kneedyn.simulate`: verification, paper reproduction, sweeps."""
