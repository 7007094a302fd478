"""The site level.

One site's plan turned into telescope queues, and re-dispatch on faults and weather.
"""
