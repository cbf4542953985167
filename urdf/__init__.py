"""The shipped arms: DH specs (``<name>.yaml``) and the URDF generated from each.

This folder is installed as the resource package ``arm._shipped`` (see setup.py); the file
only makes it a regular package so that editable installs can import it too.
"""
