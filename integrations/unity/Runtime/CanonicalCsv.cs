using System;
using System.Globalization;
using System.IO;
using System.Text;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Writes meshgaze's canonical gaze CSV in its head-pose form (docs/formats.md), plus a
    /// <c>stimulus</c> column: one row per sample, invariant culture, floats with 9 significant
    /// digits (G9, which round-trips a float) and times with 17 (G17, a double).
    /// <para>
    /// Crash story: rows go to <c>PATH.partial</c>, flushed to the operating system once a frame
    /// in whole rows; <see cref="Close"/> renames it to <c>PATH</c>. After a crash the
    /// <c>.partial</c> file holds the session up to the last completed frame and reads as it is
    /// (rename it; if the machine itself lost power, drop a cut-off last line). An existing file
    /// of either name is never overwritten.
    /// </para>
    /// </summary>
    public sealed class CanonicalCsvWriter : IDisposable
    {
        /// <summary>The header, in the order of the row fields.</summary>
        public const string Header =
            "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw," +
            "eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z,valid,model_yaw_deg,stimulus";

        readonly string finalPath;
        readonly string partialPath;
        readonly StringBuilder row = new StringBuilder(256);
        StreamWriter writer;

        /// <summary>The file being written until <see cref="Close"/>.</summary>
        public string PartialPath { get { return partialPath; } }
        /// <summary>The file the recording has after <see cref="Close"/>.</summary>
        public string FinalPath { get { return finalPath; } }

        public CanonicalCsvWriter(string path)
        {
            finalPath = path;
            partialPath = path + ".partial";
            if (File.Exists(finalPath)) throw new IOException("refusing to overwrite the recording " + finalPath);
            string dir = Path.GetDirectoryName(Path.GetFullPath(path));
            if (!string.IsNullOrEmpty(dir)) Directory.CreateDirectory(dir);
            // CreateNew: a .partial file left by a crashed session is kept, never truncated.
            var stream = new FileStream(partialPath, FileMode.CreateNew, FileAccess.Write, FileShare.Read);
            writer = new StreamWriter(stream, new UTF8Encoding(false));
            writer.NewLine = "\n";
            writer.WriteLine("# meshgaze Unity recorder: unity frame (left-handed, y up, z forward), metres; " +
                             "head pose in the world, eye and gaze in the head frame; scenes/<stimulus>.toml");
            writer.WriteLine(Header);
            writer.Flush();
        }

        /// <summary>A float as the CSV writes it: G9, invariant culture (round-trips).</summary>
        public static string F(float v) { return v.ToString("G9", CultureInfo.InvariantCulture); }

        /// <summary>A double as the CSV and scene files write it: G17, invariant culture.</summary>
        public static string D(double v) { return v.ToString("G17", CultureInfo.InvariantCulture); }

        void Field(string s) { row.Append(s).Append(','); }
        void Field(Vector3 v) { Field(F(v.x)); Field(F(v.y)); Field(F(v.z)); }

        /// <summary>Appends one row; nothing reaches the disk before <see cref="Flush"/>.</summary>
        public void WriteRow(string subject, double t, Vector3 headPosition, Quaternion headRotation,
                             Vector3 eyeOrigin, Vector3 gaze, bool valid, double modelYawDeg, string stimulus)
        {
            if (writer == null) throw new ObjectDisposedException(partialPath);
            row.Length = 0;
            Field(subject);
            Field(D(t));
            Field(headPosition);
            Field(F(headRotation.x)); Field(F(headRotation.y)); Field(F(headRotation.z)); Field(F(headRotation.w));
            Field(eyeOrigin);
            Field(gaze);
            Field(valid ? "1" : "0");
            Field(D(modelYawDeg));
            row.Append(stimulus);
            writer.WriteLine(row.ToString());
        }

        /// <summary>Hands the rows written so far to the operating system.</summary>
        public void Flush()
        {
            if (writer != null) writer.Flush();
        }

        /// <summary>Flushes, closes and renames the file to its final name.</summary>
        public void Close()
        {
            if (writer == null) return;
            writer.Flush();
            writer.Dispose();
            writer = null;
            File.Move(partialPath, finalPath);
        }

        public void Dispose() { Close(); }
    }
}
