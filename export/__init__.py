"""gesturelink export: everything that makes a model (data, training, ONNX export, quantization). Uses torch."""
