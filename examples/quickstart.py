"""Solve an exploratory LQ problem in closed form and check it two ways (README, "Using it")."""

from exploratory import LQProblem, evaluate_policy, solve

p = LQProblem(A=-0.5, B=1.0, C=0.2, D=0.3, M=1.0, R=0.1, N=1.0, P=0.2, Q=-0.1, rho=1.0, lam=0.1)
sol = solve(p)  # Theorem 4: V(x) = k2 x^2 / 2 + k1 x + k0, the optimum N(theta1 x + theta2, phi)
print(sol.policy)
print(f"k2, k1, k0 = {sol.k2:.6f}, {sol.k1:.6f}, {sol.k0:.6f}")
print(f"V(1.3) = {sol.value(1.3):.10f}")
print(f"V(1.3) from the moment equations of pi* = {evaluate_policy(p, sol.policy).value(1.3):.10f}")
print(f"HJB residual at 1.3 below 1e-12: {abs(sol.hjb_residual(1.3)) < 1e-12}")
print(f"exploration cost = {sol.exploration_cost:.6f} = lam / (2 rho) (Theorem 8)")
for r in sol.roots:  # both roots of the quadratic (33) for k2, each with its status
    print(f"root k2 = {r.k2:.6f}: {r.status}")
