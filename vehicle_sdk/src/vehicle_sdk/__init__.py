"""Rendezvous vehicle SDK: the dashcam computer's side of the rendezvous.

Receives and checks a rider's sealed IMU stream, detects and tracks people in the camera's view,
computes their motion features, runs the ONNX encoders, decides which person carries the phone
and sends the result back.
"""
