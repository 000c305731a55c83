"""The experiments' drivers: jobs and how they run, the paper's reproduction, the generalization
benchmark, parameter sweeps and the export of their artefacts (:mod:`uavma.reporting` writes their results)."""
