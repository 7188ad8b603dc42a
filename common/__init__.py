"""The foundation every package of therblig may import, and which imports none of them.

``common.errors`` holds the one root of the errors a user can cause and fix
(:class:`~common.errors.TherbligError`); ``common.files`` holds the one atomic writer, the
strict-JSON writer and the safe NPZ reader.  Nothing here knows robots or gestures: it is what
``gestures`` and ``skills`` (the two leaves of the layering) share.
"""
