"""The offline browser viewer (``crawler-ros view``, ``crawler-ros demo --view``), on Rerun.

``entities`` is the one mapping from the crawler's state records to Rerun entities and the
blueprint that lays them out; a recorded bag (``recording``) and a live run
(``live``, the only module here that imports ROS) both log through it. ``server`` runs
Rerun's own web viewer and gRPC proxy on 127.0.0.1, with Rerun's analytics off.
"""
