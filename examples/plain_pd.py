"""A plain joint-space PD, written by following docs/controllers.md (the guide's example)."""

from veloce_mj.control.controller import Controller, register
from veloce_mj.control.layout import Layout, vector


@register("plain_pd")
class PlainPD(Controller):
    """tau = kp (q_d - q) + kd (q_dot_d - q_dot) per joint."""

    layout = Layout(
        params=(vector("kp", "N m/rad"), vector("kd", "N m s/rad")),
        table=(vector("q_d", "rad"), vector("q_dot_d", "rad/s")),
        signals=(vector("tau_pd", "N m"),),
    )

    def __init__(self, kp: float = 600.0, kd: float = 4.0) -> None:
        self.kp, self.kd = kp, kd

    def setup(self, context):
        traj = context.trajectory
        return {"kp": self.kp, "kd": self.kd, "q_d": traj.q, "q_dot_d": traj.q_dot}

    @staticmethod
    def law(k, t, q, q_dot, tau, p, s, tab, sig):
        for j in range(4):
            tau[j] = p.kp[j] * (tab.q_d[k, j] - q[j]) + p.kd[j] * (tab.q_dot_d[k, j] - q_dot[j])
            sig.tau_pd[j] = tau[j]
