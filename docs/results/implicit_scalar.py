"""Period error and amplitude of the implicit schemes of assrsim::implicit (Bathe with the
TR-BDF2 split, and the trapezoidal rule) on the scalar oscillator q'' = -w^2 q at h = 0.01 s,
for the first three dry bending modes of the 20-element paper fish (T2: 2.7518, 7.4168,
14.161 Hz). Each stage is solved exactly (the equation is linear), so this is the scheme's own
error. Run: python3 docs/results/implicit_scalar.py (see docs/results/perf.md)."""
import math
def step(q,v,w,h,scheme):
    g=lambda q,v: -w*w*q
    a0=g(q,v)
    if scheme=='trap':
        G=h/2; qp=q+h*v+G*G*a0; vp=v+G*a0
        a=(-w*w*qp)/(1+w*w*G*G)  # a = g(qp+G^2 a)
        return qp+G*G*a, vp+G*a
    gm=2-math.sqrt(2); G=gm*h/2; h1=gm*h
    qp=q+h1*v+G*G*a0; vp=v+G*a0
    a=(-w*w*qp)/(1+w*w*G*G); qg=qp+G*G*a; vg=vp+G*a
    c1=(1-gm)/(gm*h); c2=-1/((1-gm)*gm*h)
    vp2=-G*(c1*v+c2*vg); qp2=G*(vp2-c1*q-c2*qg)
    a=(-w*w*qp2)/(1+w*w*G*G)
    return qp2+G*G*a, vp2+G*a
for f in [2.7518,7.4168,14.161]:
    w=2*math.pi*f; h=0.01
    for sch in ['bathe','trap']:
        q,v=1.0,0.0; t=0; ups=[]; prev=q; n=int(20/h); amp=[]
        for k in range(n):
            q,v=step(q,v,w,h,sch); t+=h
            if prev<0<=q: ups.append(t-h+h*(-prev)/(q-prev))
            prev=q
        T=(ups[-1]-ups[0])/(len(ups)-1)
        # amplitude decay per period via energy
        print(f"f={f} {sch}: period error {(T*f-1)*100:+.3f} %, amplitude after 20 s {math.hypot(q, v/w):.4f}")
