"""Two controllers on one task, side by side: the paper's closed-form DLS against QP-SRI.

Both run the shipped NAO tray spec in the kinematic simulator; the table shows what separates
them: convergence, the largest joint speed, limit violations and the tick time.
"""

from rich.console import Console
from rich.table import Table

import cdtsqp
from cdtsqp.data import TASKS_DIR

scenario = cdtsqp.load_scenario(TASKS_DIR / "nao_tray.yaml")
names = ["cf-dls", "qp-sri"]
summaries = [cdtsqp.run_scenario(scenario, name).summary for name in names]

table = Table("", *names, title=f"{scenario.name}: {scenario.spec.description}")
table.add_row("converged", *[str(s.converged) for s in summaries])
for k, task in enumerate(scenario.tasks):
    table.add_row(f"{task.name} final ‖e‖ [{task.unit}]", *[f"{s.tasks[k].final_error:.2e}" for s in summaries])
table.add_row("max |q̇| [rad/s]", *[f"{s.qdot_max:.3f}" for s in summaries])
table.add_row("limit violations [ticks]", *[str(s.position_violations_total + s.velocity_violations_total)
                                            for s in summaries])
table.add_row("tick median [µs]", *[f"{s.tick_us_median:.0f}" for s in summaries])
Console(width=80).print(table)
