"""The per-slot solvers: the best precoders of one slot for given antennas
(:func:`~uavma.solvers.beams.solve_beams`), and the best antennas with them (:func:`~uavma.solvers.slot.solve_slot`)."""
