"""Covariance matching's pull on a constant state (docs/results/noise.md).

A scalar random walk filter (H = 1, R = 1) at its steady state for a walk variance q, run on
a state that does not move. The mean square of its corrections d = K v, over q, against the
prediction 2 (1 - g) / (2 - g), where g = K is the steady-state gain. Run: python3 matching_pull.py
"""
import numpy as np
rng=np.random.default_rng(5)
R=1.0
for q in [1e-2,1e-3,1e-4]:
    # steady-state filter for a random walk with variance q, H = 1
    P=1.0
    for _ in range(10000):
        Pm=P+q; K=Pm/(Pm+R); P=(1-K)*Pm
    a=K; x=0.0; xh=0.0; d2=[]
    # truth constant (true q = 0), filter with q
    N=400000
    n=rng.normal(size=N)
    for i in range(N):
        v=(x+n[i])-xh
        d=K*v; xh+=d; d2.append(d*d)
    print(f"q={q:g} gain g={a:.4f} E[d^2]/q={np.mean(d2[1000:])/q:.4f} predicted 2(1-g)/(2-g)={2*(1-a)/(2-a):.4f}")
