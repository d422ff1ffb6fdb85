using System;
using System.IO;
using System.Text;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// The scene file of one stimulus in meshgaze's single-stimulus TOML format
    /// (docs/formats.md, "Scene"): Unity's frame, metres, the stimulus' world position,
    /// orientation at zero yaw and uniform scale, and its turntable.
    /// </summary>
    public struct SceneDescription
    {
        public string stimulus;
        public Vector3 position;
        /// <summary>The orientation at zero turntable yaw (meshgaze's <c>mesh_rotation</c>).</summary>
        public Quaternion rotation;
        public float scale;
        public float turntableSpeedDegPerSecond;
        public float turntableStartYawDeg;

        /// <summary>Whether two trials put the mesh at the same pose (the turntable may differ:
        /// the rows carry the yaw).</summary>
        public bool SamePose(SceneDescription o)
        {
            return position.x == o.position.x && position.y == o.position.y && position.z == o.position.z
                && rotation.x == o.rotation.x && rotation.y == o.rotation.y && rotation.z == o.rotation.z
                && rotation.w == o.rotation.w && scale == o.scale;
        }

        /// <summary>The TOML text.</summary>
        public string ToToml()
        {
            var f = new Func<float, string>(CanonicalCsvWriter.F);
            var s = new StringBuilder();
            s.Append("# meshgaze scene of stimulus \"").Append(stimulus).Append("\", written by the Unity recorder\n");
            s.Append("units = \"m\"\n");
            s.Append("handedness = \"unity\"\n");
            s.Append("mesh_position = [").Append(f(position.x)).Append(", ").Append(f(position.y)).Append(", ")
             .Append(f(position.z)).Append("]\n");
            s.Append("mesh_rotation = [").Append(f(rotation.x)).Append(", ").Append(f(rotation.y)).Append(", ")
             .Append(f(rotation.z)).Append(", ").Append(f(rotation.w)).Append("]\n");
            s.Append("mesh_scale = ").Append(f(scale)).Append("\n");
            s.Append("up_axis = \"y\"\n\n");
            s.Append("[turntable]\n");
            s.Append("speed_deg_s = ").Append(f(turntableSpeedDegPerSecond)).Append("\n");
            s.Append("start_yaw_deg = ").Append(f(turntableStartYawDeg)).Append("\n");
            return s.ToString();
        }

        /// <summary>Writes the file atomically: a temporary file renamed over the target.</summary>
        public void Write(string path)
        {
            string dir = Path.GetDirectoryName(Path.GetFullPath(path));
            if (!string.IsNullOrEmpty(dir)) Directory.CreateDirectory(dir);
            WriteAtomically(path, ToToml());
        }

        /// <summary>Writes <paramref name="text"/> to <c>path.tmp</c> and renames it to <paramref name="path"/>.</summary>
        public static void WriteAtomically(string path, string text)
        {
            string tmp = path + ".tmp";
            File.WriteAllText(tmp, text, new UTF8Encoding(false));
            if (File.Exists(path)) File.Replace(tmp, path, null);
            else File.Move(tmp, path);
        }
    }
}
