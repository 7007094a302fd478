"""The telescope level.

What a telescope does with a task (slew, expose, judge quality).
"""
