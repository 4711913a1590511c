from personalizer import convergence


def test_a_settled_estimate_converged_and_a_moving_one_did_not():
    settled = [1.0 + 0.01 * k for k in range(30)] + [1.5] * 25
    assert convergence.converged(settled) and convergence.spread(settled) == 0.0
    moving = [1.0 + 0.01 * k for k in range(60)]
    assert not convergence.converged(moving)
    assert abs(convergence.spread(moving) - 0.24) < 1e-12


def test_too_few_reaches_never_converged():
    assert convergence.spread([1.2] * 24) is None
    assert not convergence.converged([1.2] * 24)
