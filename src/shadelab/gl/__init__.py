"""The OpenGL backend (moderngl, headless EGL).  Nothing here is imported by the CPU path, and
moderngl itself is imported only when a context is first made (backend.get_context)."""
