"""Design an LQR with python-control for the Bebop error model, fly it in gusts, compare with the shipped LQR."""
import control, matplotlib, numpy as np
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import ctrlgraph

T = 0.01                                        # the diagrams' period, s
lam = np.array([0.4349, 0.4364, 3.0992, -0.398])  # damping γ2, γ4, γ6, γ8 (docs/model.md S1)
A = np.block([[-np.diag(lam), np.zeros((4, 4))], [np.eye(4), np.zeros((4, 4))]])  # S2.1 at ψ = 0
B = np.vstack([np.eye(4), np.zeros((4, 4))])    # x = [q̇ − q̇ᵈ; q − qᵈ], u = K x
Q, R = np.diag([1.2, 1.2, 1, 1, 1, 1, 5, 5]), 0.15 * np.eye(4)  # the paper's weights (§6.7)
K, _, _ = control.dlqr(np.eye(8) + T * A, T * B, Q, R)  # python-control: u = −K x

mine = ctrlgraph.run("examples/python/lqr_gain.ron", scenario="gusts", set={"ctrl.k": -K})
shipped = ctrlgraph.run("graphs/standalone/lqr.ron", scenario="gusts")
for r, label in [(mine, "python-control dlqr"), (shipped, "shipped RecursiveLqr")]:
    print(f"{label:22s} MAE {r.metrics['mae_m']:.4f} m, peak {r.metrics['peak_m']:.4f} m")
    err = np.sqrt(sum(r.log[f"err.x[{i}]"] ** 2 for i in (4, 5, 6)))  # |q − qᵈ| in x, y, z
    plt.plot(r.log["t"], err, label=label)
plt.xlabel("t [s]")
plt.ylabel("position error [m]")
plt.legend()
plt.savefig("lqr_python_control.png", dpi=120)
print("wrote lqr_python_control.png")
