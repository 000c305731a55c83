"""The per-slot solvers: the best precoders of one slot (:func:`~uavma.solvers.beams.solve_beams`);
the antennas too (``solve_slot``) next."""
