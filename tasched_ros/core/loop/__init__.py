"""The per-horizon survey loop, once: plan a day, (dispatch and execute elsewhere), close it.

:class:`~.survey_loop.SurveyLoop` is driven in-process by the offline simulator and over ROS by
the ``global_scheduler`` node; the rules for when a horizon's books close (:mod:`.closing`) and
what a replan covers (:mod:`.replan`) live here too, so that both drivers follow them alike.
"""
