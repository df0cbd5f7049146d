"""``walker`` that reports its peak memory: ``python measured_walker.py PEAK_FILE ARGS...`` (or its text
with ``python -c``) runs ``walker ARGS`` and writes its peak resident size in kB (VmHWM) to PEAK_FILE
as it exits; each process that draws or waits to draw its still pictures
(:mod:`gait_search.picture_worker`, forked from it) writes its own to ``PEAK_FILE.PID``.

VmHWM, not the parent's ``wait4`` ru_maxrss: that would also count the image of the forking
benchmark, which Linux carries across exec. It runs the console script's entry
(:mod:`gait_search.entry_point`, or ``gait_search.cli.main`` in a checkout from before it), which
ends the process with ``os._exit`` from its last exit handler: the peak is written there too.
"""
import atexit
import os
import sys


def vmhwm(pid="self") -> str:
    with open(f"/proc/{pid}/status") as status:
        return next(line for line in status if line.startswith("VmHWM")).split()[1]


PARENT = os.getpid()
atexit.register(lambda: open(sys.argv[1], "w").write(vmhwm()))
_exit = os._exit


def exit_measured(status):  # the console script's exit without teardown; the children's own os._exit
    if os.getpid() == PARENT:
        open(sys.argv[1], "w").write(vmhwm())
    _exit(status)


os._exit = exit_measured
try:
    import gait_search.picture_worker as pictures
except ImportError:  # a checkout from before the picture worker
    pictures = None
if pictures is not None:
    draw, close = pictures._draw, pictures.PictureWorker.close

    def drawn(*args):  # runs in the picture processes
        done = draw(*args)
        open(f"{sys.argv[1]}.{os.getpid()}", "w").write(vmhwm())
        return done

    def closed(self):  # a child that drew nothing (a long walk draws its pictures itself)
        child = self._process
        if child is not None and not os.path.exists(f"{sys.argv[1]}.{child.pid}"):
            try:
                open(f"{sys.argv[1]}.{child.pid}", "w").write(vmhwm(child.pid))
            except (OSError, StopIteration):  # it has already exited
                pass
        close(self)

    pictures._draw, pictures.PictureWorker.close = drawn, closed
try:
    from gait_search.entry_point import main
except ImportError:  # a checkout from before the console script's own entry
    from gait_search.cli import main

sys.exit(main(sys.argv[2:]))
