# All current piloted-aircraft tracks, published by the traffic node at a fixed rate on /traffic/tracks.
std_msgs/Header header                # stamp: time the track picture refers to; frame_id: "world"
TrafficTrack[] tracks
