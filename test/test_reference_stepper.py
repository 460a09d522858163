"""The exact solver against an independent incremental-minimisation time-stepper."""

from __future__ import annotations

import random

import pytest
from reference import IncrementalStepper

from crawler_ros.model import Crawler, CrawlerParams, Step
from crawler_ros.model.strategies import gait_steps


def random_history(seed: int, n: int, count: int) -> list[Step]:
    rng = random.Random(seed)
    return [Step(rng.uniform(0.3, 1.5), tuple(rng.uniform(-4, 4) for _ in range(n)))
            for _ in range(count)]


CASES = [
    ("backward", CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5),
     gait_steps("backward", 8.0, 1.0) * 2),
    ("both_ways", CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5),
     gait_steps("both_ways", 8.0, 1.0) * 2),
    ("random N=2", CrawlerParams([1.0, 2.0], [1.0, 0.5], 1.0, 1.5), random_history(1, 2, 6)),
    ("random N=3", CrawlerParams([1.0, 0.5, 2.0], [0.8, 1.0, 1.2], [1.0, 0.7, 1.2, 0.9], 1.4),
     random_history(2, 3, 5)),
]


@pytest.mark.parametrize("name,params,steps", CASES, ids=[c[0] for c in CASES])
def test_stepper_converges_to_exact_solution(name: str, params: CrawlerParams,
                                             steps: list[Step]) -> None:
    exact = Crawler(params)
    exact.run(steps)
    errors = []
    for dt in (0.25, 0.025, 0.0025):
        ref = IncrementalStepper(params.stiffness, params.rest_length, params.friction_forward,
                                 params.friction_backward)
        ref.run([(s.duration, s.eps_rate) for s in steps], dt)
        errors.append(max(abs(a - b) for a, b in zip(ref.x, exact.legs)))
    # agreement improves as the step shrinks: by at least 5x per 10x shorter step (the
    # stepper is first order where a step straddles a corner of K, exact elsewhere), down
    # to the minimiser's own tolerance
    for coarse, fine in zip(errors, errors[1:]):
        assert fine <= max(coarse / 5.0, 1e-8), errors
    assert errors[-1] < 1e-3, errors
