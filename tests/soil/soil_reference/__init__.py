"""The soil contact as it was at revision 53fcee2 (before the closed-form failure angle).

``reece.py``, ``contact.py`` and ``terrain.py`` are ``git show 53fcee2:twin/soil/<m>.py``
with only the ``twin.soil.<m>`` imports pointed here (and sorted; ``fill.py`` did not change,
so the reference contact uses ``twin.soil.fill``): the reference (old path) of
``test_soil_equivalence.py`` and ``tools/bench_soil.py``. Do not edit them: they are the
record of what the twin computed, the failure angle by a 9-point grid of trial wedges refined
by Brent's method to 1e-8 rad.
"""
