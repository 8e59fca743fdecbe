from setuptools import setup

package_name = "radloc_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/bridge.yaml"]),
        ("share/" + package_name + "/launch", ["launch/bridge.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="radloc maintainers",
    maintainer_email="maintainers@radloc.invalid",
    description="Bridge between a robot and radloc online",
    license="MIT OR Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["bridge = radloc_bridge.node:main"]},
)
