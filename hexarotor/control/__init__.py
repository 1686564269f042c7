"""What the controller is asked to track: position references (hover, steps, circle, Lissajous) and attitude
references (Euler and rotation forms). The control laws and allocators themselves are in hexarotor.controllers."""
