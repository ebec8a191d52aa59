"""The controller-side watchdog: a DMC program that stops the wheels when the host falls silent.

A Galil keeps executing its last jog whatever happens to the host, so a dead driver, a hung
computer or a cut cable would leave the cart driving with nobody in control. On every connect the
driver downloads this program and starts it in thread 1; on every tick it refreshes the heartbeat
``hb=TIME`` (the controller's own clock, so no clocks need agreeing). Every 10 ms the program
checks the heartbeat's age; when it exceeds ``tmo`` ms while an axis is moving, it stops both axes
at the emergency deceleration ``dce`` [counts/s^2] and counts the trip in ``trips``, once per
trip (``wdst`` latches it). The driver reads ``trips`` every tick, so it knows the wheels were
stopped under it and begins again (BG) with its next command.

Variables (Galil: lowercase, at most eight characters): ``hb`` heartbeat [ms of TIME], ``tmo``
timeout [ms], ``dce`` deceleration [counts/s^2], ``trips`` stops made, ``wdst`` 1 while a stop
for the current silence has been made.
"""

from __future__ import annotations

__all__ = ['WATCHDOG_LABEL', 'WATCHDOG_PROGRAM', 'WATCHDOG_THREAD', 'setup_commands']

WATCHDOG_LABEL = 'WDOG'
WATCHDOG_THREAD = 1
WATCHDOG_PROGRAM = (
    '#WDOG',
    'IF (((TIME-hb)>tmo)&(_BGA|_BGB))',
    'IF (wdst=0)',
    'DC dce,dce',
    'ST AB',
    'trips=trips+1',
    'wdst=1',
    'ENDIF',
    'ELSE',
    'wdst=0',
    'ENDIF',
    'WT 10',
    'JP #WDOG',
)


def setup_commands(timeout_s: float, decel_counts_s2: float) -> list[str]:
    """The commands that set the watchdog's variables and start it (after HX and the DL)."""
    return [
        f'tmo={round(timeout_s * 1000.0)}',
        f'dce={round(decel_counts_s2)}',
        'trips=0',
        'wdst=0',
        'hb=TIME',
        f'XQ #{WATCHDOG_LABEL},{WATCHDOG_THREAD}',
    ]
