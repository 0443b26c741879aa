"""Decision time of the contact-learning learner with a large memory.

    python benchmarks/contact_learning.py [--memory 10000] [--decisions 500]

One decision: the per-component standard deviation of all stored features and the new one,
the k = 4 nearest stored observations under it, and the best expected reward among them. The
learner's brute-force scan (scipy's standardised Euclidean ``cdist``; running sums keep the std
O(features)) against scikit-learn's ``NearestNeighbors``, which has to be refitted at every
decision because the scaling changes with every new observation. One core. Target: <= 5 ms
with 10,000 stored observations.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _machine import machine, record_results
from sklearn.neighbors import NearestNeighbors
from threadpoolctl import threadpool_limits

from tvgd.contact_learning.learner import InstanceLearner

LIMITS = (0.05, 0.05, 0.0125, np.pi / 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--memory", type=int, default=10000)
    ap.add_argument("--decisions", type=int, default=500)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    n_features = 24                                        # the contact variant's feature vector
    learner = InstanceLearner(n_features, LIMITS, k=4, rng=np.random.default_rng(1))
    scales = rng.uniform(1e-3, 1e3, n_features)            # components of very different units
    for i in range(a.memory):
        learner.record(rng.normal(size=n_features) * scales, learner.random_action(), float(rng.random() < 0.5),
                       int(rng.integers(-1, i)) if i else -1)
    learner.last_failed = False
    queries = rng.normal(size=(a.decisions, n_features)) * scales
    # the recovery rule's decision after a failure: the same memory, its 16 nearest and this pose's failures
    recovering = InstanceLearner(n_features, LIMITS, k=4, rng=np.random.default_rng(1), policy="recover")
    for f, act, rew, par in zip(learner.features, learner.actions, learner.rewards, learner.parents):
        recovering.record(f, act, float(rew), int(par))
    recovering.record(queries[0], recovering.random_action(), 0.0)          # the last attempt failed

    def recover_decision(f):
        recovering.last_failed = True
        return recovering.decide(f)

    def sklearn_neighbours(f):
        X = np.vstack([learner.features, f])
        std = X.std(axis=0)
        std[std == 0] = 1
        nn = NearestNeighbors(n_neighbors=4).fit(learner.features / std)
        return nn.kneighbors((f / std)[None], return_distance=False)[0]

    def sklearn_decision(f):
        near = sklearn_neighbours(f)
        return near[np.argmax(learner.expected_rewards()[near])]

    rows = []
    with threadpool_limits(1):
        for name, decide in (("learner (scipy cdist, running std)", learner.decide),
                             ("learner, policy=recover after a failure (16 nearest)", recover_decision),
                             ("scikit-learn NearestNeighbors, refitted per decision", sklearn_decision)):
            times = []
            for q in queries:
                t0 = time.perf_counter()
                decide(q)
                times.append(time.perf_counter() - t0)
            ms = np.asarray(times) * 1000
            rows.append((name, np.median(ms), np.percentile(ms, 99)))
    same = all(np.array_equal(learner.nearest(q), sklearn_neighbours(q)) for q in queries[:50])
    lines = [f"| decision, {a.memory} stored observations x {n_features} features, k = 4, one core | median (ms) | "
             "p99 (ms) | target |", "|---|---|---|---|"]
    lines += [f"| {name} | {med:.3f} | {p99:.3f} | <= 5 |" for name, med, p99 in rows]
    lines.append(f"\nthe same 4 neighbours in the same order in 50 decisions: {same}")
    text = "\n".join(lines) + "\n"
    print(f"Machine: {machine()}\n\n{text}")
    print("results:", record_results("contact_learning_speed", {"decision": text}))


if __name__ == "__main__":
    main()
