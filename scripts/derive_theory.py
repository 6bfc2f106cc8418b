"""Symbolic re-derivation (sympy) of the clamped helix first order from the printed delta phi.

Lengths in units of q = Lam/(2 pi) (so s = q x, L = q X, R0 = q sa); EI = 1.
Uses eq. deltaphilongexpression (verified against quadrature) and integer n
(sin X = 0, cos X = 1), and prints delta d3, I1, I2, J1..J4, delta A, B, D.
"""
import sympy as sp

x, X, sa, ca, h, ax, az, zr, w = sp.symbols("x X s_a c_a h A_x A_z zeta_r omega", real=True)
q = 1
R = sa  # R0 = q sin(alpha)
cot = ca / sa
L = X
s = x
ph, phL, psi = x, X, x - X
S2 = s**2 / 2 - L * s
AX, AZ, ZR = ax * R, az * R, zr * w * ca
dphi = sp.Matrix([
    AX * (-h * cot) * (q**2 * sp.sin(ph) - q * s * sp.cos(phL) + S2 * sp.sin(phL))
    + AZ * h * (2 * q**2 * sp.sin(ph) - q * s * sp.cos(phL) - q * ((s - L) * sp.cos(ph) + L))
    + ZR * R * (q * sp.sin(ph) - s * sp.cos(phL)),
    AX * cot * (q**2 * (sp.cos(ph) - 1) + q * s * sp.sin(phL) + S2 * sp.cos(phL))
    + AZ * (-2 * q**2 * (sp.cos(ph) - 1) - q * s * sp.sin(phL) - q * (s - L) * sp.sin(ph))
    + ZR * h * R * (-q * (sp.cos(ph) - 1) - s * sp.sin(phL)),
    AX * h * (S2 + q**2 * (sp.cos(psi) - sp.cos(phL))) + ZR * S2 * ca,
])
d3 = sp.Matrix([-sa * sp.sin(x), h * sa * sp.cos(x), ca])
r0 = sp.Matrix([R * sp.cos(x), h * R * sp.sin(x), ca * s])
integer_n = {sp.sin(X): 0, sp.cos(X): 1}


def simp(e):
    e = sp.expand(sp.expand_trig(e)).subs(integer_n)
    return sp.simplify(e.subs({h**2: 1, h**3: h, ca**2: 1 - sa**2}))


dd3 = (dphi.cross(d3)).applyfunc(lambda e: sp.expand(sp.expand_trig(e)).subs(integer_n).subs({h**2: 1, h**3: h}))
xs = sp.symbols("xs")
dr = dd3.applyfunc(lambda e: sp.integrate(e.subs(x, xs), (xs, 0, x)))
dr = dr.applyfunc(lambda e: sp.expand(e.subs(integer_n)).subs({h**2: 1, h**3: h}))
I1 = sp.integrate(sp.expand(sp.cos(x) * dr[0] + h * sp.sin(x) * dr[1]), (x, 0, X))
I2 = sp.integrate(sp.expand(sp.sin(x) * dd3[0] - h * sp.cos(x) * dd3[1]), (x, 0, X))
J1 = sp.integrate(dd3[2], (x, 0, X))
dtxr = dd3.cross(r0) + d3.cross(dr)
J2 = sp.integrate(sp.expand(dtxr[2]), (x, 0, X))
J3 = sp.integrate(sp.expand(s * dr[2]), (x, 0, X))
J4 = sp.integrate(sp.expand(r0.dot(dr)), (x, 0, X))
for name, e in [("I1", I1), ("I2", I2), ("J1", J1), ("J2", J2), ("J3", J3), ("J4", J4)]:
    e = sp.expand(e.subs(integer_n).subs({sp.sin(X): 0, sp.cos(X): 1, h**2: 1, h**3: h}))
    print(name, "=", sp.collect(sp.factor_terms(e), [X, ax, az, zr], evaluate=True))
