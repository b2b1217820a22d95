"""What a part of a run (fluid, DEM, coupling) provides to the one loop (coupler/run/loop.py).

Every method has a do-nothing default, so a part implements only what it has.  The loop calls,
in a fresh run: `attach(loop)` (at construction), `start()`, then the first `check`/`write_rows`;
per step (after the stepper advanced every part): `after_step()`, `check(due)`, and when output
is due `write_rows(first=False)`; at the end `before_finish()`, the last frame, `finish()`; on an
InstabilityError `on_failure()`; on a signal `on_interrupt()`, then the checkpoint.
`checkpoint()` / `restore()` carry the part's whole state.
"""


class Part:
    name = "part"
    csv_files = ()          # CSV series this part appends to (removed on a fresh start, cut back on restore)

    def attach(self, loop):
        self.loop = loop

    # ------------------------------------------------------------- the loop's calls
    def start(self):
        """A fresh run, before the first frame: first rows, initial exchange."""

    def after_step(self):
        """Work after every step (the fluid's stability check and exclusions, per-step rows)."""

    def output_due(self):
        """True when this part has a series row or snapshot due at loop.t."""
        return False

    def check(self, due, first=False):
        """Stop with an InstabilityError if the state is unsound (due: output is due now)."""

    def write_rows(self, first):
        """The series rows and snapshots due at loop.t (first: the run's first rows)."""

    def before_finish(self):
        """The run reached time.end: before its last frame."""

    def finish(self):
        """After the last frame, before the last checkpoint: closing rows."""

    def on_failure(self):
        """The run is stopping unstable: write what would otherwise be lost (exclusions, breaks)."""

    def on_interrupt(self):
        """The run is stopping on a signal, before its checkpoint: write what would otherwise be
        lost (the DEM engine's bond breaks since the last check: the checkpoint does not hold them)."""

    def close(self):
        """The run ended (any way): release what the part holds (an engine)."""

    # ------------------------------------------------------------- output
    def frame_sets(self):
        """({set name: particle set}, {line set: lines} or None) for a frame."""
        return {}, None

    def frame_written(self, sets, lines):
        """A listed frame was written: ({set: count or per-frame counts}, {line set: counts})."""
        return {}, {}

    def checkpoint(self):
        """({array name: array}, {scalar name: JSON value}) of the part's state."""
        return {}, {}

    def restore(self, arrays, scalars):
        """Continue from checkpoint()'s arrays (all parts' arrays are passed) and own scalars."""

    # ------------------------------------------------------------- printing and summary
    def describe(self):
        """Lines saying what the scene implies for this part, before running."""
        return []

    def progress(self):
        """A fragment for the progress line."""
        return ""

    def particle_counts(self):
        return {}

    def cost_units(self):
        """{cost unit: count per loop step} of this part's work (coupler/scene/run_cost.py)."""
        return {}

    def expected_steps(self):
        """The loop steps to time.end, for the part that sets the step (None: not this part)."""
        return None

    def summary(self):
        """The part's entries in summary.json."""
        return {}

    def summary_text(self, sm):
        """A fragment for the 'done: ...' line."""
        return ""

    def summary_lines(self, sm):
        """Lines printed after the 'done' line."""
        return []
