# A wrench with reference coordinate frame and timestamp
std_msgs/Header header
geometry_msgs/Wrench wrench
