"""The simulated world a survey meets.

Weather traces, dome closures and telescope faults.
"""
