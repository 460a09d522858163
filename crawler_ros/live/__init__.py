"""The live view: what the Foxglove bridge (``crawler_foxglove``) serves, without ROS.

``channels`` maps the crawler's topics to WebSocket channels and resolves names in a
namespace; ``params`` maps the simulator's parameter table to Foxglove parameters and back;
``services`` validates the JSON service requests a client sends; ``scene`` builds the 3D
scene (``foxglove.SceneUpdate``) from the state; ``layout`` is the shipped Foxglove layout.
The ROS side is ``crawler_ros.nodes.foxglove_node``.
"""
