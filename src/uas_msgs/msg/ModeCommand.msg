# An operator / system command to an agent's mode machine (/uavN/mode_cmd).
uint8 CMD_TAKEOFF=1
uint8 CMD_PATROL=2
uint8 CMD_RETURN=3
uint8 CMD_LAND=4
uint8 CMD_DISABLE=5
uint8 CMD_RESET=6                    # from DISABLED (on the ground) back to IDLE
std_msgs/Header header
uint8 command
string reason
