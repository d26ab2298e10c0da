"""The status line and the error line at the top of the control panel.

Status: state (paused, running, finished, error), simulated time, achieved speed (simulated /
wall seconds, "1x" = real time), the real-time factor RTF = wall / simulated and the pacing;
in real time also the overruns of the HIL ticks and the worst lateness
(:class:`rollerrig.pacing.Pacer`: a tick that started more than a quarter period late).
A simulation error shows below it until a reset clears it.
"""

from __future__ import annotations

import viser

from rollerrig.dashboard.session import Snapshot


class StatusView:
    """Two markdown lines; each is re-sent only when its text changes."""

    def __init__(self, gui: viser.GuiApi, pacing_labels: dict[str, str]) -> None:
        self.pacing_labels = {v: k for k, v in pacing_labels.items()}
        self.status = gui.add_markdown("**paused**, t = 0.000 s")
        self.error = gui.add_markdown("", visible=False)

    def update(self, snap: Snapshot) -> None:
        speed = snap.speed
        rtf = f"{1.0 / speed:.3g}" if speed > 0 else "-"
        text = (
            f"**{snap.state}**, t = {snap.time:.3f} s &nbsp; speed {speed:.3g}x real time "
            f"(RTF {rtf}), pacing: {self.pacing_labels[snap.pacing]}"
        )
        report = snap.pacing_report
        if report and report.get("ticks"):
            text += (
                f", {report['overruns']} overrun(s) in {report['ticks']} ticks "
                f"({report['overruns_off_cpu']} off the CPU), worst lateness "
                f"{report['worst_lateness_ms']:.1f} ms"
            )
        if text != self.status.content:
            self.status.content = text
        if snap.error:
            self.show_error(f"Simulation error: {snap.error} (press Reset)")
        elif self.error.visible:
            self.error.visible = False

    def show_error(self, message: str) -> None:
        content = f"**{message}**"
        if self.error.content != content:
            self.error.content = content
        if not self.error.visible:
            self.error.visible = True
