"""The live view: what the Foxglove bridge (``crawler_foxglove``) serves, without ROS.

``channels`` maps the crawler's topics to WebSocket channels and resolves names in a
namespace; ``forwarding`` keeps the messages the bridge needs again (the state, the latched
topics); ``timing`` is the clients' time and the scene's pace; ``params`` maps the
simulator's parameter table to Foxglove parameters and back and caches their values;
``services`` validates the JSON service requests a client sends; ``scene`` builds the 3D
scene (``foxglove.SceneUpdate``) from the state; ``playback`` is Foxglove's playback bar in
front of ``crawler_replay``; ``gate`` is the port, which takes clients of every generation
of the protocol; ``layout`` is the shipped Foxglove layout; ``sdklog`` bounds the SDK's log.
The ROS side is ``crawler_ros.nodes.foxglove_node``.
"""
